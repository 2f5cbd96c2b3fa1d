# Antrum lab service: the REST API on 8000 and the viser 3D view on 8080.
#   docker-compose up                                  simulated rig
#   docker-compose --profile serial up antrum-serial   the real rig on /dev/ttyACM0
# Binding 0.0.0.0 needs ANTRUM_API_TOKEN: without it the service refuses to start.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# The project is installed editable in place: the service finds migrations/ and web/ relative to
# its own source (backend/db/migrate.py), so the tree must stay where it was installed from.
# The locked versions first (their layer is kept while only the sources change), then the
# project with no dependency of its own choosing.
COPY requirements.lock ./
RUN pip install -r requirements.lock
COPY pyproject.toml README.md alembic.ini ./
COPY controller ./controller
COPY hardware ./hardware
COPY loop ./loop
COPY backend ./backend
COPY antrum ./antrum
COPY migrations ./migrations
COPY web ./web
RUN pip install --no-deps -e .

# Non-root; dialout gives the serial device to the user in the serial variant.
RUN useradd --create-home --uid 1000 --groups dialout antrum \
    && mkdir -p /data \
    && chown antrum:antrum /data
USER antrum

ENV ANTRUM_DATABASE_URL=sqlite:////data/antrum.db \
    ANTRUM_RIG=sim
VOLUME ["/data"]
EXPOSE 8000 8080

HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/status', timeout=4)"]

CMD ["antrum", "serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]
