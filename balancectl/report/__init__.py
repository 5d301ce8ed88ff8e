"""Reports: self-contained HTML pages of compare and the demo."""
