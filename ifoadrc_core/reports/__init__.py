"""Command-line reports built on the core (accuracy tables, studies)."""
