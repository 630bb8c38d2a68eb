-- START: claim a job as TAKE does and mark it running in its record, in one step
--   (RedisQueue.start); after lines.lua, take_fn.lua.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] node, [3] lease seconds, [4] the room channel, [5] the job
--   records' prefix (<p>:job:), [6] the wall time it starts (JSON), [7] this run's name
--   (<p>:start:<unique>), kept a minute.
-- Returns: TAKE's four, then the record as HGETALL gives it after the marking: status
--   "running", started [6], one more attempt; a finished job's unchanged (its status one of
--   service.store.FINISHED, JSON-encoded), a gone job's empty. False (nil) if nothing waits.

-- redis-py resends a script whose reply timed out: the resend answers with the job the
-- first run started, which would otherwise stay claimed and counted as attempted.
local before = redis.call('GET', ARGV[7])
if before then
  local found = cjson.decode(before)
  found[5] = redis.call('HGETALL', ARGV[5] .. found[1])
  return found
end
local found = take(ARGV[2], ARGV[3], ARGV[4])
if not found then return false end
redis.call('SET', ARGV[7], cjson.encode(found), 'PX', 60000)
local record = ARGV[5] .. found[1]
local status = redis.call('HGET', record, 'status')
if status and status ~= '"succeeded"' and status ~= '"failed"' and status ~= '"cancelled"'
then
  redis.call('HSET', record, 'status', '"running"', 'started', ARGV[6])
  redis.call('HINCRBY', record, 'attempts', 1)
end
found[5] = redis.call('HGETALL', record)
return found
