"""One module per subcommand: inputs in, a frozen result out; nothing printed or plotted."""
