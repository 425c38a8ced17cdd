"""Top-level modules for student code (see `occugrid.ros`): a `sys.path` entry, not imported as
`occugrid.ros.site` except by packaging, which needs this file to install the directory."""
