"""The SAC learner: its networks and update (`sac`, read `reference` first), the flat Adam,
the replay, and the actor worker that runs half of each update in a second process."""
