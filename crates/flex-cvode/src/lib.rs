//! Safe CVODE integration over sundials-sys. (In progress.)
