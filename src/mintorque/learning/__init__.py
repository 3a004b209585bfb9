"""Learning the preview window: random line tasks, a Gymnasium environment, CMA-ES training and
the evaluation against the whole-trajectory optimum. An application of the library: it runs the
compiled rollouts (`mintorque.fast`) and the optimum (`mintorque.optimum`); the policies it
trains are `mintorque.schemes.window.WindowPolicy`."""
