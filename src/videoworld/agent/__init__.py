"""Neural players: the trained transformer (with its tokenizer) generating the next board."""
