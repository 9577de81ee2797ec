"""A second plant for cbf_transport, built on MuJoCo: cables that can go slack, UAVs that touch."""
