"""The graspkit command line: one thin Typer module per subcommand over the library."""
