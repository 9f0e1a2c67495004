from sdf import *

# Bottom sphere
bottom = sphere(1.5)

# Middle sphere
middle = sphere(1)
middle = middle.translate((0, 0, 1.75))

# Top sphere
top = sphere(0.5)
top = top.translate((0, 0, 3))

# Nose cone
nose = capped_cone(Z, Z * 0.5, 0.1)
nose = nose.rotate(pi, X)
nose = nose.translate((0, 0, 3))

# Combine all shapes
snowman = bottom | middle | top | nose

# Save as STL file
snowman.save('snowman_with_nose.stl')
