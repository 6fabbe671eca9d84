//! Model files (TOML): parsing, validation and located error messages. (In progress.)
