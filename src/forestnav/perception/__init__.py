"""perception layer: LiDAR point clouds to obstacle boxes (ground removal, clustering, boxes, tracking)."""
