//! A report as plain blocks — headings, paragraphs, commands, tables, figures — written once
//! and rendered twice: Markdown (`report.md`) and a self-contained HTML page (`report.html`)
//! whose images are the run's own files, referenced by relative paths.

use crate::plot::arm::html_escape;

/// One block of a report.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A heading of `level` (1–3).
    Heading(u8, String),
    /// A paragraph; text between backticks is code.
    Text(String),
    /// Command lines, one per line.
    Commands(Vec<String>),
    /// A table: header, then rows of cells (text between backticks is code).
    Table(Vec<String>, Vec<Vec<String>>),
    /// Figures: (image path relative to the report, caption, optional link target).
    Figures(Vec<Figure>),
}

/// A figure of a report.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The image (PNG), relative to the report.
    pub image: String,
    /// Caption.
    pub caption: String,
    /// What the figure links to (its SVG, or an animation), relative to the report.
    pub link: Option<String>,
}

/// The report as Markdown.
pub fn markdown(blocks: &[Block]) -> String {
    let mut out = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                out.push_str(&format!("{} {text}\n\n", "#".repeat(*level as usize)));
            }
            Block::Text(text) => out.push_str(&format!("{text}\n\n")),
            Block::Commands(lines) => {
                out.push_str("```sh\n");
                for l in lines {
                    out.push_str(l);
                    out.push('\n');
                }
                out.push_str("```\n\n");
            }
            Block::Table(header, rows) => {
                let cell = |c: &String| c.replace('|', "\\|");
                out.push_str(&format!(
                    "| {} |\n|{}\n",
                    header.iter().map(cell).collect::<Vec<_>>().join(" | "),
                    "---|".repeat(header.len())
                ));
                for r in rows {
                    out.push_str(&format!(
                        "| {} |\n",
                        r.iter().map(cell).collect::<Vec<_>>().join(" | ")
                    ));
                }
                out.push('\n');
            }
            Block::Figures(figs) => {
                for f in figs {
                    let img = format!("![{}]({})", f.caption, f.image);
                    match &f.link {
                        Some(l) => out.push_str(&format!("[{img}]({l})\n")),
                        None => out.push_str(&format!("{img}\n")),
                    }
                }
                out.push('\n');
            }
        }
    }
    out
}

/// Inline text for HTML: escaped, with `code` spans, **strong** and *emphasised* text.
fn inline(text: &str) -> String {
    let mut out = String::new();
    for (i, part) in text.split('`').enumerate() {
        if i % 2 == 1 {
            out.push_str(&format!("<code>{}</code>", html_escape(part)));
        } else {
            out.push_str(&emphasis(&html_escape(part)));
        }
    }
    out
}

/// `**a**` → <strong>a</strong>, then `*a*` → <em>a</em>; a mark without its pair stays.
fn emphasis(text: &str) -> String {
    let pairs = |text: &str, mark: &str, tag: &str| -> String {
        let parts: Vec<&str> = text.split(mark).collect();
        // With an odd number of marks the last one has no pair: it stays as written.
        let paired = if parts.len() % 2 == 1 {
            parts.len()
        } else {
            parts.len() - 1
        };
        let mut out = String::new();
        for (i, p) in parts.iter().enumerate() {
            if i >= paired {
                out.push_str(mark);
                out.push_str(p);
            } else if i % 2 == 1 {
                out.push_str(&format!("<{tag}>{p}</{tag}>"));
            } else {
                out.push_str(p);
            }
        }
        out
    };
    pairs(&pairs(text, "**", "strong"), "*", "em")
}

/// The report as a self-contained HTML page titled `title`. A script at load time writes into
/// the page whether every image loaded (`#load-check`, with `data-bad` and `data-total`) and
/// records any script error (`data-errors` on the body).
pub fn html(title: &str, blocks: &[Block]) -> String {
    let mut body = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, text) => {
                let id: String = text
                    .to_lowercase()
                    .chars()
                    .map(|c| if c.is_alphanumeric() { c } else { '-' })
                    .collect();
                body.push_str(&format!(
                    "<h{level} id=\"{}\">{}</h{level}>\n",
                    html_escape(&id),
                    inline(text)
                ));
            }
            Block::Text(text) => body.push_str(&format!("<p>{}</p>\n", inline(text))),
            Block::Commands(lines) => {
                body.push_str("<pre><code>");
                for l in lines {
                    body.push_str(&html_escape(l));
                    body.push('\n');
                }
                body.push_str("</code></pre>\n");
            }
            Block::Table(header, rows) => {
                body.push_str("<table>\n<thead><tr>");
                for h in header {
                    body.push_str(&format!("<th>{}</th>", inline(h)));
                }
                body.push_str("</tr></thead>\n<tbody>\n");
                for r in rows {
                    body.push_str("<tr>");
                    for c in r {
                        body.push_str(&format!("<td>{}</td>", inline(c)));
                    }
                    body.push_str("</tr>\n");
                }
                body.push_str("</tbody>\n</table>\n");
            }
            Block::Figures(figs) => {
                body.push_str("<div class=\"figures\">\n");
                for f in figs {
                    let img = format!(
                        "<img src=\"{}\" alt=\"{}\">",
                        html_escape(&f.image),
                        html_escape(&f.caption)
                    );
                    let img = match &f.link {
                        Some(l) => format!("<a href=\"{}\">{img}</a>", html_escape(l)),
                        None => img,
                    };
                    body.push_str(&format!(
                        "<figure>{img}<figcaption>{}</figcaption></figure>\n",
                        inline(&f.caption)
                    ));
                }
                body.push_str("</div>\n");
            }
        }
    }
    format!(
        r#"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<script>
window.addEventListener("error", (e) => {{
  const what = e.message || ("cannot load " + (e.target && (e.target.src || e.target.href)));
  document.body.dataset.errors = (document.body.dataset.errors || "") + what + "; ";
}}, true);
window.addEventListener("load", () => {{
  const images = Array.from(document.images);
  const bad = images.filter((i) => !(i.complete && i.naturalWidth > 0));
  const p = document.getElementById("load-check");
  p.dataset.total = images.length;
  p.dataset.bad = bad.length;
  p.textContent = bad.length === 0
    ? "All " + images.length + " images loaded."
    : bad.length + " of " + images.length + " images did not load: " + bad.map((i) => i.getAttribute("src")).join(", ");
}});
</script>
<style>
body {{ font-family: sans-serif; max-width: 1250px; margin: 1.5em auto; padding: 0 1em; color: #222; line-height: 1.4; }}
table {{ border-collapse: collapse; margin: 0.8em 0; }}
th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
th:first-child, td:first-child {{ text-align: left; }}
th {{ background: #f2f2f2; }}
pre {{ background: #f6f6f6; padding: 0.6em; overflow-x: auto; }}
.figures {{ display: flex; flex-wrap: wrap; gap: 0.8em; }}
figure {{ margin: 0; width: 400px; }}
figure img {{ width: 100%; border: 1px solid #ddd; }}
figcaption {{ font-size: 0.85em; }}
#load-check {{ color: #666; font-size: 0.85em; }}
</style>
</head>
<body>
{body}<p id="load-check">Checking the images…</p>
</body>
</html>
"#,
        title = html_escape(title)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_both_forms() {
        let blocks = vec![
            Block::Heading(1, "A & B".into()),
            Block::Text("run `flex x`, **bold** and *Title*, 2 * 3".into()),
            Block::Table(
                vec!["a".into(), "b".into()],
                vec![vec!["1|2".into(), "<3>".into()]],
            ),
            Block::Figures(vec![Figure {
                image: "d/f.png".into(),
                caption: "c".into(),
                link: Some("d/f.svg".into()),
            }]),
        ];
        let md = markdown(&blocks);
        assert!(
            md.contains("# A & B\n") && md.contains("| 1\\|2 | <3> |"),
            "{md}"
        );
        assert!(md.contains("[![c](d/f.png)](d/f.svg)"), "{md}");
        let h = html("t", &blocks);
        assert!(h.contains("<h1 id=\"a---b\">A &amp; B</h1>"), "{h}");
        assert!(h.contains("run <code>flex x</code>") && h.contains("<td>&lt;3&gt;</td>"));
        assert!(
            h.contains("<strong>bold</strong> and <em>Title</em>, 2 * 3"),
            "{h}"
        );
        assert!(h.contains("<a href=\"d/f.svg\"><img src=\"d/f.png\" alt=\"c\"></a>"));
    }
}
