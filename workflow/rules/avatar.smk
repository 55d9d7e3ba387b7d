# Stage 2 (BoothAvatar), rendering and the final avatar/<subject> target: filled by the BoothAvatar issue.
