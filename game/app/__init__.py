"""The game: arcade Views (level select, play, result) and the play, edit and render commands."""
