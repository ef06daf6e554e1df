228ebf3
