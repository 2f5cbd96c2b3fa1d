# Antrum lab service. `docker-compose up` runs the simulated rig; the real rig:
#   ANTRUM_SERIAL_DEVICE=/dev/ttyACM0 docker-compose --profile serial up antrum-serial
# ANTRUM_API_TOKEN must be set (in the shell or an .env file beside this file): the service binds
# 0.0.0.0 inside the container and refuses to do so without a token.

x-antrum: &antrum
  build: .
  image: antrum:latest
  command: ["antrum", "serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]
  ports:
    - "8000:8000"
    - "8080:8080"
  volumes:
    - antrum-data:/data
  restart: unless-stopped
  healthcheck:
    test:
      - "CMD"
      - "python"
      - "-c"
      - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/status', timeout=4)"
    interval: 15s
    timeout: 5s
    start_period: 20s
    retries: 3

services:
  antrum:
    <<: *antrum
    environment:
      ANTRUM_RIG: sim
      ANTRUM_DATABASE_URL: sqlite:////data/antrum.db
      ANTRUM_API_TOKEN: ${ANTRUM_API_TOKEN:?set ANTRUM_API_TOKEN to the token clients must send}

  # The real rig: the Arduino's serial device passed through. Same ports as `antrum`: run one.
  antrum-serial:
    <<: *antrum
    profiles: ["serial"]
    environment:
      ANTRUM_RIG: serial
      ANTRUM_SERIAL_PORT: /dev/ttyACM0
      ANTRUM_DATABASE_URL: sqlite:////data/antrum.db
      ANTRUM_API_TOKEN: ${ANTRUM_API_TOKEN:?set ANTRUM_API_TOKEN to the token clients must send}
    devices:
      - "${ANTRUM_SERIAL_DEVICE:-/dev/ttyACM0}:/dev/ttyACM0"

volumes:
  antrum-data:
