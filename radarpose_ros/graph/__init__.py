"""Running node graphs: the launcher, the demo and live graphs, start-up signal handling."""
