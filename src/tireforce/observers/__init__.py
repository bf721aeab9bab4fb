"""Physics observers (placeholder ``__init__`` on the sideslip branch; owned by the observers branch)."""
