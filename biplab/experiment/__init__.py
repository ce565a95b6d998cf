"""Where sim, vision and rl meet: the vision-guided goal and (issue 4) the experiment loop."""
