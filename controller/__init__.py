"""Pure numerics (numpy, scipy and the standard library only): the bellow model, the control laws,
the desired motion, identification, the contact model and how a loop is judged."""
