"""Views of a finished run: its logged states replayed on the run's own cell model (`scene.Replay`), rendered to video (`render`)."""
