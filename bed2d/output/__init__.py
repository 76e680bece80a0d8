"""What a person reads (no pymunk): figures in the paper's style, the animated GIF, forcelaw.json and summary.md."""
