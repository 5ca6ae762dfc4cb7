"""`python -m jaxocc.evaluate`: evaluate a planner or a policy file (see jaxocc.evaluation.evaluate)."""
from jaxocc.evaluation.evaluate import main

if __name__ == "__main__":
    main()
