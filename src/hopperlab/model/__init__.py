"""A hopper as plain, validated, immutable data, and as a TOML file."""
