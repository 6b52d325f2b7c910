"""One module per subcommand: inputs in, a frozen result out; never prints or plots."""
