"""The `wbmpc` command line: one module per subcommand."""
