# The Virtual Robot service on the simulated default cell. Build: docker build -t vrobot .
# Run:   docker run -p 8000:8000 -p 8080:8080 -e VROBOT_TOKEN=<secret> vrobot
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY config ./config
COPY robots ./robots
COPY server ./server
COPY console ./console
RUN pip install --no-cache-dir . && useradd --create-home vrobot
USER vrobot
# Compile the core's numba kernels into the image (numba's user cache, ~/.cache): a container then starts in a
# second instead of compiling for ~15 s at every start.
ENV NUMBA_CACHE_DIR=/home/vrobot/.cache/numba
RUN python -c "from config.loader import load_cell; from server.runtime.core import load_core; load_core(load_cell('inspection'))"
EXPOSE 8000 8080
# Binding all interfaces is deliberate inside a container (the port mapping decides what is reachable);
# the operator token is then required: set VROBOT_TOKEN, otherwise a generated one is printed in the log.
CMD ["vrobot", "serve", "--host", "0.0.0.0"]
