"""What traces a scene: the backend protocol and its one hit record, exact spheres and
ellipsoids (analytic), triangle meshes through embreex (mesh), and combinations of both."""
