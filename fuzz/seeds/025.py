from sdf import *

link = rounded_box((2, 1, 0.5), 0.1)
chain = link

for i in range(9):
    link = link.translate((0, 0, 0.6))
    chain += link

chain.save('out.stl')
