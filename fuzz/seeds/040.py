from sdf import *

# Create a sphere
sphere = sphere()

# Create a box with a square hole in the center
hole_size = 0.5
box_with_hole = box(1) - rounded_box((hole_size, hole_size, 1), 0.1)

# Combine the sphere and the box with a hole
f = sphere & box_with_hole

f.save('out.stl')
