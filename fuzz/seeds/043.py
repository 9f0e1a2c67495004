from sdf import *

head = sphere(1.5).translate((0, 0, 1.5))
hat = cylinder(1, 0.5).translate((0, 0, 3))
eyes = sphere(0.2).translate((-0.5, 0.5, 2.5)) | sphere(0.2).translate((0.5, 0.5, 2.5))
nose = sphere(0.3).translate((0, 0, 2.5))
mouth = cylinder(0.4, 0.2).translate((0, -0.5, 2.3))

clown = head | hat | eyes | nose | mouth

clown.save('out.stl')
