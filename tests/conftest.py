"""Suite-wide test configuration: puts ``tests/`` on the import path for shared helpers
(``hostile``), as pytest's rootdir-relative import mode does for each test folder."""
