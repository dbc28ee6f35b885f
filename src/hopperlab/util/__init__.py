"""Checks on what users give, and files written whole or not at all."""
