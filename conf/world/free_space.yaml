# No obstacles; the sensor image is all zeros.
name: free_space
periodic: false   # ignored in free space
