"""Command line: ``hopperlab <command>`` (``main``) and the paper's whole job (``paper``)."""
