"""`python -m jaxocc.train`: train an agent (see jaxocc.training.run)."""
from jaxocc.training.cli import main

if __name__ == "__main__":
    main()
