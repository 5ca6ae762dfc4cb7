"""`python -m jaxocc.evaluate`: evaluate a planner or a policy file (see jaxocc.evaluation.evaluate)."""
from jaxocc.processes import end_with_parent
from jaxocc.evaluation.evaluate import main

if __name__ == "__main__":
    end_with_parent()  # a run started by a study ends with it
    main()
