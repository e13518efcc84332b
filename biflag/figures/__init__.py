"""What a reader sees: the paper's figures and the studies', the ipywidgets explorers, and REPRODUCTION.md."""
