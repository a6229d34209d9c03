"""The MuJoCo side: the arm's model, the kinematic and dynamic replays, video and drawing."""
