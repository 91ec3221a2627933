# Learned C_i: dimension i attends over the other dimensions' (identity, action) embeddings (MAAC-style).
name: attention
embed: 32          # width D of the embeddings and of the context c_i
heads: 4
temperature: 10.0  # divides the attention logits (our reading of the paper's "softmax tau 10")
