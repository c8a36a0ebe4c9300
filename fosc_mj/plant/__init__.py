"""The plant: parameters, the MJCF model and its edits (effects), the compiled engine plant."""
