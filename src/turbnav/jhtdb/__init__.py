"""JHTDB flow source (see turbnav.jhtdb.flow); importing this never imports the client."""
