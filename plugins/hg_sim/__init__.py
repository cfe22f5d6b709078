"""Built-in simulation plugins: the MuJoCo iiwa 7 R800 (`sim`) and its flange F/T sensor (`ft`)."""
