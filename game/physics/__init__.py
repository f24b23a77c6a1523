"""The rigid side: the pymunk Space, collider snapshots, the swept clamp and coupling."""
