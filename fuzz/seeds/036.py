from sdf import *

dumbbell = rounded_cylinder(0.5, 0.1, 2) | rounded_cylinder(0.5, 0.1, 2).translate((0, 0, 2.5))

dumbbell.save('out.stl')
