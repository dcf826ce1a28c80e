"""Plane geometry every package shares (numpy only, the bottom layer of the house plan): angle wrapping
(`geometry.angles`), obstacles and distances in the horizontal plane (`geometry.planar`), and the dock frame
(`geometry.frames`). Pure functions of their arguments."""
