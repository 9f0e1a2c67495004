from sdf import *

# Create a sphere
sphere = sphere()

# Create a box with a square hole in the center
box_with_hole = box(1) - box(0.5)

# Combine the sphere and the box with a hole
f = sphere & box_with_hole

f.save('out.stl')
