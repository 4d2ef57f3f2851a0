"""Generated bad inputs for every loader: the property is "a result or one project error, never a hang"."""
