"""`python -m jaxocc`: the JAX-only main job (see jaxocc.evaluation.demo)."""
from jaxocc.evaluation.demo import main

if __name__ == "__main__":
    main()
