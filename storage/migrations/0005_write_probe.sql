-- Scratch table of Store::probe_write: one row inserted and deleted inside a transaction, so a
-- full disk or quota fails the probe. Never holds a committed row.
CREATE TABLE write_probe (b BLOB NOT NULL);
