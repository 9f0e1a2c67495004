from sdf import *

# Base of the tower
base = cylinder(2)
base -= cylinder(1)

# Middle section of the tower
middle = capped_cylinder(-Z, Z, 1)

# Top section of the tower
top = sphere()

# Combine all sections of the tower
tower = base | middle.translate((0, 0, 1)) | top.translate((0, 0, 2))

# Save the tower as 'out.stl'
tower.save('out.stl')
