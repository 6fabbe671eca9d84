//! Overrides of values in a model or task file, given on the command line as `KEY=VALUE`
//! (`flex ... --set duration=3 --set model.joint[1].link.elements=2`).
//!
//! An override changes the file's text, not the loaded description: the changed text then goes
//! through the file's own loader, so an overridden value is checked exactly as a value written
//! in the file (type, range, unknown key), and an error about it names the key and the
//! `--set` it came from.
//!
//! Keys are dotted paths as in the loaders' messages: `knots`, `start.shoulder`,
//! `integrator.rtol`, `joint[1].link.hinge.stiffness` (array indices from 0, in file order). A
//! task file's `model.` prefix addresses the model file it names ([`Override::split_model`]).
//! Values are TOML values (`3`, `1e-9`, `true`, `[0, 0, 1]`, `"bdf"`); a value that is not
//! valid TOML is taken as a string, so `--set integrator.method=bdf` needs no quotes.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use toml_edit::{DocumentMut, Item, Value};

use super::source::{KeyPath, Seg};
use super::FileError;

/// The key prefix by which a task's override addresses the model file the task names.
pub const MODEL_PREFIX: &str = "model";

/// One `KEY=VALUE` override.
#[derive(Debug, Clone)]
pub struct Override {
    /// Where the value goes.
    pub key: KeyPath,
    /// The new value.
    pub value: Value,
    /// The override as the user wrote it, for messages.
    pub text: String,
}

/// A `KEY=VALUE` that cannot be read as an override.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{text}`: {message}")]
pub struct OverrideSyntaxError {
    /// The override as written.
    pub text: String,
    /// What is wrong.
    pub message: String,
}

impl FromStr for Override {
    type Err = OverrideSyntaxError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = |message: &str| OverrideSyntaxError {
            text: text.to_owned(),
            message: message.to_owned(),
        };
        let (key, value) = text
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=VALUE, e.g. duration=3"))?;
        let key = parse_key(key.trim()).map_err(|m| bad(&m))?;
        let value = value.trim();
        if value.is_empty() {
            return Err(bad("the value is empty"));
        }
        // Not valid TOML (e.g. `bdf`, `../models/x.toml`): the string as written.
        let value = value
            .parse::<Value>()
            .unwrap_or_else(|_| Value::from(value));
        Ok(Override {
            key,
            value: value.decorated("", ""),
            text: text.to_owned(),
        })
    }
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// Parses `a.b[2].c` into a key path: keys of letters, digits, `_` and `-`, each optionally
/// followed by `[index]`s.
fn parse_key(key: &str) -> Result<KeyPath, String> {
    if key.is_empty() {
        return Err("the key is empty".into());
    }
    let mut segs = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(format!(
                "`{part}` is not a key (letters, digits, `_`, `-`, then optional [index])"
            ));
        }
        segs.push(Seg::Key(name.to_owned()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| format!("`{part}`: an index is written [n]"))?;
            let index: usize = rest[1..close]
                .parse()
                .map_err(|_| format!("`{part}`: `{}` is not an index ≥ 0", &rest[1..close]))?;
            segs.push(Seg::Index(index));
            rest = &rest[close + 1..];
        }
    }
    Ok(KeyPath(segs))
}

impl Override {
    /// Splits a task's overrides into the task's own and the model's (keys under `model.`,
    /// with the prefix removed).
    pub fn split_model(overrides: &[Override]) -> (Vec<Override>, Vec<Override>) {
        let mut task = Vec::new();
        let mut model = Vec::new();
        for o in overrides {
            match o.key.0.split_first() {
                Some((Seg::Key(k), rest)) if k == MODEL_PREFIX && !rest.is_empty() => {
                    model.push(Override {
                        key: KeyPath(rest.to_vec()),
                        ..o.clone()
                    })
                }
                _ => task.push(o.clone()),
            }
        }
        (task, model)
    }

    /// The overrides of a model file read on its own: keys with or without the `model.` prefix.
    pub fn for_model_file(overrides: &[Override]) -> Vec<Override> {
        let (plain, prefixed) = Self::split_model(overrides);
        plain.into_iter().chain(prefixed).collect()
    }
}

/// `text` (the file at `path`) with every override applied, in order; missing tables on a
/// key's path are created. Fails, naming the key, when a key's path runs through a value that
/// is not a table, or indexes an array beyond its end.
pub fn apply(text: &str, path: &Path, overrides: &[Override]) -> Result<String, FileError> {
    if overrides.is_empty() {
        return Ok(text.to_owned());
    }
    // A syntax error is the loader's to report, with its line.
    let Ok(mut doc) = text.parse::<DocumentMut>() else {
        return Ok(text.to_owned());
    };
    for o in overrides {
        let fail = |message: String| FileError {
            path: path.to_owned(),
            line: None,
            key: o.key.to_string(),
            message: format!("--set {}: {message}", o.text),
        };
        set(doc.as_item_mut(), &o.key.0, o.value.clone()).map_err(fail)?;
    }
    Ok(doc.to_string())
}

/// Sets `value` at `segs` below `item`.
fn set(item: &mut Item, segs: &[Seg], value: Value) -> Result<(), String> {
    let Some((seg, rest)) = segs.split_first() else {
        // Keep the old value's spacing and trailing comment.
        let value = match item.as_value() {
            Some(old) => {
                let d = old.decor();
                let (pre, suf) = (d.prefix().cloned(), d.suffix().cloned());
                let mut v = value;
                *v.decor_mut() = toml_edit::Decor::new(
                    pre.unwrap_or_else(|| " ".into()),
                    suf.unwrap_or_else(|| "".into()),
                );
                v
            }
            None => value,
        };
        *item = Item::Value(value);
        return Ok(());
    };
    match seg {
        Seg::Key(k) => {
            let inline = matches!(item, Item::Value(Value::InlineTable(_)));
            let table = item
                .as_table_like_mut()
                .ok_or_else(|| format!("`{k}`'s parent is not a table"))?;
            if table.get(k).is_none() {
                if rest.is_empty() {
                    table.insert(k, Item::Value(value));
                    return Ok(());
                }
                let new = match (inline, &rest[0]) {
                    (_, Seg::Index(_)) => {
                        return Err(format!("`{k}` is not in the file, so it has no index"))
                    }
                    (true, Seg::Key(_)) => Item::Value(Value::InlineTable(Default::default())),
                    (false, Seg::Key(_)) => {
                        let mut t = toml_edit::Table::new();
                        t.set_implicit(true);
                        Item::Table(t)
                    }
                };
                table.insert(k, new);
            }
            let child = table.get_mut(k).expect("inserted above");
            if !rest.is_empty() && !child.is_table_like() && !matches!(rest[0], Seg::Index(_)) {
                return Err(format!("`{k}` is a value, not a table"));
            }
            if rest.is_empty() && child.is_table_like() && !value.is_inline_table() {
                return Err(format!("`{k}` is a table; set one of its keys"));
            }
            set(child, rest, value)
        }
        Seg::Index(i) => {
            if let Some(array) = item.as_array_of_tables_mut() {
                let len = array.len();
                let t = array
                    .get_mut(*i)
                    .ok_or_else(|| format!("index {i} is beyond the file's {len} entries"))?;
                let mut child = Item::Table(std::mem::take(t));
                let r = set(&mut child, rest, value);
                *array.get_mut(*i).expect("checked") = child.into_table().unwrap_or_default();
                return r;
            }
            let array = item
                .as_array_mut()
                .ok_or_else(|| format!("index {i} of a value that is not an array"))?;
            let len = array.len();
            if *i >= len {
                return Err(format!("index {i} is beyond the array's {len} elements"));
            }
            if rest.is_empty() {
                array.replace(*i, value);
                array.fmt();
                return Ok(());
            }
            let mut child = Item::Value(array.get(*i).expect("checked").clone());
            set(&mut child, rest, value)?;
            let v = child
                .into_value()
                .map_err(|_| "an array element must stay a value".to_owned())?;
            array.replace(*i, v);
            Ok(())
        }
    }
}

/// `e`, an error from loading overridden text, restated when it concerns an overridden key (or
/// a key below one): its line is dropped, since the value is not in the file, and the message
/// names the `--set` it came from.
pub fn attribute(e: FileError, overrides: &[Override]) -> FileError {
    let hit = overrides.iter().rev().find(|o| {
        let k = o.key.to_string();
        e.key == k || e.key.starts_with(&format!("{k}.")) || e.key.starts_with(&format!("{k}["))
    });
    match hit {
        Some(o) => FileError {
            line: None,
            message: format!("--set {}: {}", o.text, e.message),
            ..e
        },
        None => e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(s: &str) -> Override {
        s.parse().unwrap()
    }

    #[test]
    fn parses_keys_and_values() {
        let x = o("joint[1].link.elements=2");
        assert_eq!(x.key.to_string(), "joint[1].link.elements");
        assert_eq!(x.value.as_integer(), Some(2));
        assert_eq!(o("integrator.method=bdf").value.as_str(), Some("bdf"));
        assert_eq!(o("gamma = 1e-9").value.as_float(), Some(1e-9));
        assert!(o("axis=[0, 0, 1]").value.is_array());
        for bad in ["duration", "=3", "a..b=1", "a[x]=1", "a[1=2", "knots="] {
            assert!(bad.parse::<Override>().is_err(), "{bad}");
        }
    }

    #[test]
    fn applies_in_place_and_creates_tables() {
        let text = "# c\nduration = 5.0 # s\n\n[start]\nshoulder = 1.0\n\n[[joint]]\nname = \"a\"\n[joint.link]\nmass = 1.0\n[[joint]]\nname = \"b\"\nkp = { a = 1.0 }\n";
        let p = Path::new("t.toml");
        let out = apply(
            text,
            p,
            &[
                o("duration=3"),
                o("start.elbow=2.5"),
                o("integrator.rtol=1e-9"),
                o("joint[0].link.mass=2"),
                o("joint[1].kp.b=4"),
            ],
        )
        .unwrap();
        let v: toml::Value = toml::from_str(&out).unwrap();
        assert_eq!(v["duration"].as_integer(), Some(3));
        assert_eq!(v["start"]["elbow"].as_float(), Some(2.5));
        assert_eq!(v["start"]["shoulder"].as_float(), Some(1.0));
        assert_eq!(v["integrator"]["rtol"].as_float(), Some(1e-9));
        assert_eq!(v["joint"][0]["link"]["mass"].as_integer(), Some(2));
        assert_eq!(v["joint"][1]["kp"]["b"].as_integer(), Some(4));
        // The comment and the untouched lines stay where they were.
        assert!(out.starts_with("# c\nduration = 3 # s\n"));
        for (bad, what) in [
            ("joint[2].name=x", "beyond"),
            ("duration.x=1", "not a table"),
            ("start=1", "is a table"),
            ("nothing[0]=1", "no index"),
        ] {
            let e = apply(text, p, &[o(bad)]).unwrap_err();
            assert!(e.message.contains(what), "{bad}: {e}");
            assert!(e.message.contains(&format!("--set {bad}")), "{e}");
        }
    }

    #[test]
    fn splits_the_model_prefix() {
        let all = [
            o("knots=3"),
            o("model.joint[0].link.mass=2"),
            o("model=x.toml"),
        ];
        let (task, model) = Override::split_model(&all);
        assert_eq!(task.len(), 2);
        assert_eq!(model[0].key.to_string(), "joint[0].link.mass");
        let m = Override::for_model_file(&[o("gravity=true"), o("model.name=x")]);
        assert_eq!(m[1].key.to_string(), "name");
    }
}
