"""How a loop is judged: run metrics, the pre-run check and its lifted loop, the paper's figures."""
