from sdf import *

# Bottom sphere
bottom = sphere(1.5)

# Middle sphere
middle = sphere(1)
middle = middle.translate((0, 0, 1.75))

# Top sphere
top = sphere(0.5)
top = top.translate((0, 0, 3))

# Combine all spheres
snowman = bottom | middle | top

# Save as STL file
snowman.save('snowman.stl')
