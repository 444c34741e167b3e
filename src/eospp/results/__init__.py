"""What a run leaves behind: metrics (docs/model.md, A run), figures, files on disk."""
