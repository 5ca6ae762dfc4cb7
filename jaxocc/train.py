"""`python -m jaxocc.train`: train an agent (see jaxocc.training.run)."""
from jaxocc.processes import end_with_parent
from jaxocc.training.cli import main

if __name__ == "__main__":
    end_with_parent()  # a run started by a study ends with it
    main()
