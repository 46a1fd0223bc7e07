"""The virtual paw: synthetic camera frames and impact sounds of a TRACE Paw (docs/virtual_paw.md).

- :mod:`.unit` one paw's manufacturing variation, drawn from a unit seed
- :mod:`.elastic` contact mechanics: how force and orientation deform the dot pattern
- :mod:`.camera` image formation: ``Camera(unit).render(fx, fy, fz, roll, pitch, yaw, rng)``
- :mod:`.microphone` footstep impacts on six terrains, noise, gain, clipping; ``Stream``
- :mod:`.gait` walking scenarios with ground truth; dataset poses
- :mod:`.stimulus` the emulator's ``virtual:walk`` stimulus (``make``)
- :mod:`.stand` the emulator's ``virtual:stand`` stimulus (``make``): the robot standing
- :mod:`.seeding` each frame's ``default_rng([seed, 1, index])`` without building one
- :mod:`.generate` dataset writer; :mod:`.preview` the contact sheet
"""
