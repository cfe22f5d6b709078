"""The `hg` command line. One module per subcommand; heavy imports happen inside commands."""
