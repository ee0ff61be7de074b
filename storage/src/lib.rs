//! The league's storage: sqlx on SQLite (schema, migrations, every SQL statement).
//!
//! Empty for now; nothing here pretends to store anything yet.
